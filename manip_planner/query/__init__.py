"""A query: goals and inverse kinematics, departures, ``solve`` over one budget, and its result."""
