"""The subcommands of ``hertzfix``, one module each (:mod:`.analyze`, :mod:`.plan`,
:mod:`.plan_batch`, :mod:`.faces`), over the thin parser of :mod:`hertzfix.app.cli`; the
options they share are in :mod:`.options`. Each has ``add_parser(sub)`` and its ``cmd_*(args)``;
heavy imports stay inside the functions (``hertzfix --help`` imports none of them).
"""
