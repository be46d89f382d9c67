"""From run directories to the paper's results: fits, figures, the HTML report."""
