"""The one exception type a user can cause (bad table, bad scenario, bad setting).

The CLI turns it into one line on stderr and exit code 2.
"""


class HapjaxError(ValueError):
    """A user-facing input error: the message names the field, the value and what is allowed."""
