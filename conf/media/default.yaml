# Video and stills of the example problem (stage `media`, gompst.cell.video). The video shows
# J-GOMP, multimodal GOMP-FIT and the headline GOMP-ST side by side on one clock.
width: 480             # px per panel's view (even)
height: 360
panel_height: 200      # px of the synchronised plot under each view (sensor pressure, g_theta)
fps: 30                # frames per second of the file
slow_motion: 2.0       # simulated time runs this many times slower than the video (1: real time)
exaggeration: 5.0      # lip compression/shear drawn x this (they are 0.1-1.5 mm)
lead_s: 0.1            # settling shown before the motion starts
closeup: true          # gripper close-up inset in each view
crf: 28                # x264 constant rate factor (higher: smaller file)
trial: 0               # which trial of the evaluation to render (same seed as `evaluate`)
exposures: 8           # instants in each multi-exposure still (plus the separation, if any)
still_scale: 2         # stills at this multiple of the view size
max_video_bytes: 5000000  # the stage fails rather than write a larger video
