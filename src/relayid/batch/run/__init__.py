"""Running a batch: :func:`run_batch` checks the options, plans (:mod:`..plan`), runs the
analyses on an engine (:mod:`..engines`), commits each result -- its report file first, then
its catalog row, so a killed batch rerun ends complete and consistent -- prunes what is gone,
and writes the summary (:mod:`..summary`).

The parts: :mod:`.runner` (:func:`run_batch` and its steps), :mod:`.result` (the options and
the result), :mod:`.folder` (the output folder, the lock, the catalog's place), :mod:`.commit`
(committing each result, running the tasks, pruning), :mod:`.messages` (what the batch says)."""

from __future__ import annotations

from .commit import _Committer as _Committer
from .commit import _prune as _prune
from .commit import _run_tasks as _run_tasks
from .commit import _write_drawings as _write_drawings
from .folder import _LOCK_NAME as _LOCK_NAME
from .folder import _check_out_entries as _check_out_entries
from .folder import _check_store_writable as _check_store_writable
from .folder import _check_writable as _check_writable
from .folder import _clean_tmp as _clean_tmp
from .folder import _lock as _lock
from .folder import _lock_name as _lock_name
from .folder import _open_catalog as _open_catalog
from .folder import _reports_dir as _reports_dir
from .folder import _state as _state
from .messages import _end_line as _end_line
from .messages import _passed_text as _passed_text
from .messages import _printer as _printer
from .messages import _progress_mode as _progress_mode
from .messages import _say_catalog as _say_catalog
from .messages import _say_empty as _say_empty
from .messages import _start_line as _start_line
from .messages import _text_names as _text_names
from .result import BatchOptions as BatchOptions
from .result import BatchResult as BatchResult
from .result import _OutputFailed as _OutputFailed
from .runner import _discovered as _discovered
from .runner import _finish as _finish
from .runner import _plan as _plan
from .runner import _prepare as _prepare
from .runner import _start_run as _start_run
from .runner import _write_summary as _write_summary
from .runner import run_batch as run_batch

__all__ = ["BatchOptions", "BatchResult", "run_batch"]
