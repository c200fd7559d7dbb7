"""Figures as plotly figure data (plain dicts: ``{"data": [...], "layout": {...}}``).  They take
finished results and never compute a metric."""
