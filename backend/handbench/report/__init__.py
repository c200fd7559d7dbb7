"""The comparison report: the paper's results section for a study (HTML, PDF, CSV/JSON)."""

from handbench.report.export import table_ii_rows, write_csv, write_json
from handbench.report.html import write_html
from handbench.report.pdf import write_pdf

__all__ = ["table_ii_rows", "write_csv", "write_json", "write_html", "write_pdf"]
