"""The trainer (offline coach) process: episode placement, the judge, and the episode log."""
