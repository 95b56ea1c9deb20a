"""The live applications of ``diffprocam live --app NAME``: each module here runs one over the live loop's
sources and sinks (``run(args, log) -> exit code``) and imports its heavy dependencies inside ``run`` so
that ``diffprocam --help`` stays fast."""
