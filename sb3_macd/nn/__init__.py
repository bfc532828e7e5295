"""The two networks of MACD-RL: the cognition difference network (``cdn``) and the soft communication network (``scn``)."""
