"""rmdb-runtime: the Reconfigurable Motion Database runtime for multi-party HRI androids."""

__version__ = "0.1.0"
