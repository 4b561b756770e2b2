"""wheatnav.report: the HTML report of a simulated harvest (coverage map, plots, vision figures, metrics)."""

from wheatnav.report.html import coverage_image, line_plot_png, write_report

__all__ = ["coverage_image", "line_plot_png", "write_report"]
