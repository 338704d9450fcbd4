"""The command layer: where the Hydra configs live (``conf_dir.CONF_DIR``), the one shape of a
command's ``main`` (``scaffold.command``) and the typed checks of composed configs (``schema``,
its dataclasses in ``train_schema``, ``command_schemas``, ``groups``, checked by
``typecheck``). The commands import it; of the library, only ``reporting.grid`` does, for
``CONF_DIR`` (it composes the experiments' configs)."""
