"""The operator's console, apart from its screen: the typed operator commands and the
:class:`~gcs.console.link.ConsoleLink` a console reads a mission through (in this process,
over Zenoh, or from a flight log)."""
