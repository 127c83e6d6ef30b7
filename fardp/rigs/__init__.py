"""Rigs: where the independent data, sim and robot layers meet, one floor above them (beside commands and
the pipeline). ``sim_robot`` puts the simulator behind the robot runtime's ``Robot`` interface,
``robot_setup`` turns ``--robot flexiv|sim`` and the safety options into a robot and its limits, and
``demos`` runs the scripted demonstrator and writes the episodes to an episode dataset (the pipeline's
``demos`` stage). Keeping these here is what lets data, sim and robot never import one another."""
