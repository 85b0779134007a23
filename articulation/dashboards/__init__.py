"""dashboards subpackage."""
