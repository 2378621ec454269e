"""The shared parts of the linear MPC cueing algorithms: the prediction model, the
constraint families, the QP forms, the solver backend protocol, the drive target, the
feedback history, the MIMO QP of the four-flap seat, and :class:`LinearMPC` itself."""
