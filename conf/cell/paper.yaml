# The virtual test cell in the PAPER regime (issue 14): the gripper of the paper's cell as its
# baselines show it (J-GOMP's fast transports drop the 1.3-1.7 kg blocks, the same paths slowed to
# multimodal GOMP-FIT's durations hold, 2.0 kg is lifted and held at rest). HIDDEN physics, like
# every file of this group: nothing outside src/gompst/cell may read it; the learner and the
# planner know only the datasheet (conf/gripper) and the logs.
#
# It is the strong cell (conf/cell/strong.yaml) with the values below: a weak ejector, a leaky
# seal on stacked steel, a soft sealing lip and static friction above kinetic. Each is a physical
# value with its basis in the comment; they were chosen against the calibration targets R1-R4 of
# results/cell/README.md (the paper's baseline observations), never against a GOMP-ST outcome.
defaults:
  - strong
  - _self_

pneumatics:
  ejector_vacuum_kpa:          # the datasheet's 30 kPa ultimate vacuum (conf/gripper) of a small
    nominal: 30.0              # single-stage ejector at low supply pressure; +-3 %: the supply
    range: [29.0, 31.0]        # pressure ripple of one compressor line
  base_leak_mm2:               # a leaky seal, ~2x the strong cell's (blocks of stacked sheets,
    nominal: 0.2               # paper Fig. 6: the face is not one ground surface): static cup
    range: [0.19, 0.21]        # vacuum ~14 kPa gauge, less than half the ejector's 30 kPa

cup:
  static_friction_ratio: 1.5   # static friction of the resting lip 1.5x its kinetic (0.9 at mu 0.6;
                               # rubber/PU on dry steel: static 0.8-1.0, sliding 0.5-0.7), so a
                               # slide, once a peak has started it, goes on at the lower kinetic level
  seal_compression_mm: 0.1     # a soft sealing lip on a flat face seals until it is almost unloaded;
                               # at ~14 kPa a resting 2.0 kg block leaves ~0.2 mm of compression

calibration:
  history_pull_n: 15.0         # property 5 at this cell's smaller budget (~18 N above 1.3 kg's weight)
