"""The player processes: the agent base, the learning player, the world model, the skills, and the
four roles (kicker, receiver, defender, goalie), each runnable as ``python -m services.players.ROLE``."""
