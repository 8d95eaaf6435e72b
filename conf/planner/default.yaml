t_step_s: 0.024
d_safe: 0.5
h: 6
collision_margin_m: 0.01
