"""The real-robot runtime: a small ``Robot`` protocol (``base``), its Flexiv adapter (the simulator's,
``SimRobot``, is in :mod:`fardp.rigs.sim_robot`: the robot layer never imports the simulator), the
100 Hz command thread on a real clock (``control``), safety limits (``safety``), the observation and
recording side (``sensing``), one deployed trial (``trial``) and the on-disk upload queue (``upload``)."""
from fardp.robot.base import Frame, Robot, RobotError, RobotState, now

__all__ = ["Frame", "Robot", "RobotError", "RobotState", "now"]
