"""The command layer: the one shape of a command's ``main`` (``scaffold.command``) and every
check of what the user typed, each a ``steerlab: error:`` line, exit 2, before any data or run:
the command line before Hydra reads it (``argv``: the flags, every config group's option),
Hydra's composition errors (``composition``), the composed config against its schema
(``schema``: the dataclasses of ``train_schema``, ``command_schemas``, ``group_schemas``
and the library's options classes, with ``steerlab.schema``'s annotations, checked by
pydantic; the options that contradict each other, ``contradictions``) and a multirun before it
starts (``sweep_check``: every job composes; a search space against the schema,
``search_check``). It also turns composed configs into the values the library takes: a training
run's plan (``training_plan``) and an experiment's grid for the report (``experiment_grid``);
Hydra's callbacks call the library with values (``hydra_callbacks``, ``hydra_runtime``).
Only the commands import it; no library module does (where the configs are is the root
package's ``CONF_DIR``)."""
