"""What a config name picks: the data set sources by ``dataset.name`` (``datasets``)."""
