"""steerlab: end-to-end steering models (PilotNet + LSTM, pixel-wise orientations) as experiments.

Steering angles are in degrees everywhere inside steerlab.
"""

__version__ = "0.1.0"
