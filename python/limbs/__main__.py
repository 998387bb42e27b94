"""``python -m limbs ...`` runs the ``limbs`` command (see :mod:`limbs._cli`)."""

from ._cli import console

console()
