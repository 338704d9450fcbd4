"""Drawing for people, below every other layer: plots (``plots``), the overlay videos
(``video``) and the console table (``text_table``). It imports nothing of steerlab but
``errors``."""
