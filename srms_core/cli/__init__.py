"""The command line (``python -m srms_core``, the ``srms`` script): the argument parser
(:mod:`srms_core.cli.parser`) and the command handlers (:mod:`srms_core.cli.commands`),
which call the API layer (:mod:`srms_core.api`); ``srms_core.__main__`` runs them and
turns every error into one line and exit code 2."""
from ..exports import lazy_exports

#: submodule -> its public names
PUBLIC = {
    "parser": ("build_parser",),
    "commands": ("arm_from_args",),
}

__getattr__, __dir__, __all__ = lazy_exports(__name__, PUBLIC)
