"""Commands: one module per `crane` sub-command (its parser and its run), shared argument ranges."""
