"""pytest set-up shared by every suite of the repository: nbval's kernels on Unix sockets.

``make nbval`` runs two notebooks at once (pytest-xdist); over TCP two kernels starting
together may draw the same free port and the one that loses dies ("Address already in
use"), so nbval's kernel manager is swapped for one on Unix sockets
(:func:`molding.reporting.run_notebooks._on_unix_sockets`, as papermill's in ``make reproduce``).
"""


def pytest_configure(config):
    if config.pluginmanager.hasplugin("nbval"):
        import nbval.kernel

        from molding.reporting.run_notebooks import IPCSyncKernelManager

        nbval.kernel.KernelManager = IPCSyncKernelManager
