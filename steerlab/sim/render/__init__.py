"""The simulator's renderer: ``renderer`` (``Renderer``: a camera frame of a scene from a pose)
and the layers it draws with: ``layers`` (the per-frame geometry every layer shares),
``ground`` (road and terrain), ``sky``, ``obstacles`` and ``filters`` (the pixel filters)."""
