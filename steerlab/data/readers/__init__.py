"""Readers turn a data set folder into ``Sequence`` objects (see ``steerlab.data.sequence``)."""
