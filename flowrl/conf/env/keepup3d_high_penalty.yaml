# make_env("keepup3d_high_penalty", ...); kwargs are the task's keyword arguments.
name: keepup3d_high_penalty
frame_gap: 1           # the 3D tasks' previous frame is always t-1
kwargs: {}
