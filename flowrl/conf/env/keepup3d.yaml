# make_env("keepup3d", ...); kwargs are the task's keyword arguments.
name: keepup3d
frame_gap: 1           # the 3D tasks' previous frame is always t-1
kwargs: {}
