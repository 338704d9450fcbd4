"""Steering networks: ``PilotNetEncoder`` (per frame; its options: ``EncoderConfig``) and
``SteeringNet`` (PilotNet + LSTM)."""

from steerlab.models.pilotnet import FUSIONS, EncoderConfig, PilotNetEncoder, conv_output_sizes
from steerlab.models.steering_net import SteeringNet

__all__ = ["FUSIONS", "EncoderConfig", "PilotNetEncoder", "SteeringNet", "conv_output_sizes"]
