"""MuJoCo stand-ins for the real robot cell: three contact-rich tasks (``fardp.sim.tasks``), the
environment (``fardp.sim.env.make_env``), the scripted demonstrator (demo collection, which writes datasets, is :mod:`fardp.rigs.demos`)."""
