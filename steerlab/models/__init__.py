"""Steering networks: ``PilotNetEncoder`` (per frame) and ``SteeringNet`` (PilotNet + LSTM)."""

from steerlab.models.pilotnet import FUSIONS, PilotNetEncoder, conv_output_sizes
from steerlab.models.steering_net import SteeringNet

__all__ = ["FUSIONS", "PilotNetEncoder", "SteeringNet", "conv_output_sizes"]
