"""The vehicle side's one error type for bad input (airframe names, config files, keys, values).

``fdm`` never imports ``uavnav``, so it cannot raise ``uavnav.errors.UserError``; the CLI layer
turns an :class:`FdmConfigError` into one (one line, exit 2). It subclasses ``ValueError`` so
plain callers can catch it without importing this module.
"""


class FdmConfigError(ValueError):
    """A bad airframe name, config file, key or value; the message is one line naming it."""
