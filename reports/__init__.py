"""The report generator: ``filter-zoo report`` and the HTML comparison report it writes."""
