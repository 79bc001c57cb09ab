# make_env("chaser2d_multitexture", ...); kwargs are the task's keyword arguments (README, Tasks).
name: chaser2d_multitexture
frame_gap: 1           # the code's previous frame for the 2D tasks (pre_state_dt = 2)
kwargs: {}
