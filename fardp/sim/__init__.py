"""MuJoCo stand-ins for the real robot cell: three contact-rich tasks (``fardp.sim.tasks``), the
environment (``fardp.sim.env.make_env``), the scripted demonstrator and demo collection."""
