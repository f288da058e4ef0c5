"""The one exception type for a user's mistake (bad file, bad parameter, impossible request).

The CLI turns a `UserError` into one sentence on stderr and exit status 2; anything else is a bug.
"""


class UserError(ValueError):
    """Bad input from the user. The message is one sentence that names the input and what to do."""
