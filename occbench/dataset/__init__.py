"""occbench's dataset format: LeRobot v3.0 folders that replay exactly.

    format       the LeRobot features, ``DemoDataset`` (create, resume, save whole episodes),
                 ``open_lerobot`` and the exact column reads
    sidecar      ``meta/occbench/``: what the data is of, the model, one record per episode
    journal      an episode's save all or nothing, across crashes
    conventions  how images are keyed and oriented (``occbench``, ``libero``; entry points)

The recorder (``occbench.collect``) writes these folders; replay, view, the LIBERO
export, CALVIN and the policies' data loaders read them. Nothing here imports those.
"""
