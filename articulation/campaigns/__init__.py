"""campaigns subpackage."""
