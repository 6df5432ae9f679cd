"""One library function per command, typed settings in, what it made out.

Scripts and notebooks call these; ``contact_viewer.cli`` only turns the command line into
their settings, calls one of them and prints what it returns. Nothing here reads
``argparse`` or ``sys.argv``.
"""
