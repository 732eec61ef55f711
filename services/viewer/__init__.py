"""``freekick view``: a browser viewer of a live run (the monitor stream) or of a ``--record`` game log.

app.py is the web server (aiohttp, WebSocket push), live.py the bus subscriber, gamelog.py the game-log
reader, frames.py what both turn a monitor record into, episodes.py the learners' panel (chosen cells,
policies, outcome), beside.py how ``freekick train/reproduce --view`` start it; static/ is the page.
"""
