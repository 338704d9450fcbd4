"""The command layer: where the Hydra configs live (``CONF_DIR``), the one shape of a
command's ``main`` (``scaffold.command``) and the typed checks of composed configs
(``schema``). Library code never imports this package; commands do."""
