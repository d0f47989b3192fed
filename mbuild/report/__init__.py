"""The validation report (markdown + JSON + figures), the HTML page and the conversion report."""
