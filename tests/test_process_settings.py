"""What importing hairstudio sets for the process: numpy's huge-page advice is off."""

import os
import subprocess
import sys

import pytest

# Prints whether numpy advises huge pages (``_set_madvise_hugepage`` returns the old setting).
_PROBE = "import numpy; print((getattr(numpy, '_core', None) or numpy.core).multiarray._set_madvise_hugepage(True))"


def _advice(imports: str, **environment) -> str:
    env = {k: v for k, v in os.environ.items() if k != "NUMPY_MADVISE_HUGEPAGE"}
    env.update(environment)
    done = subprocess.run([sys.executable, "-c", f"{imports}; {_PROBE}"], env=env,
                          capture_output=True, text=True, check=True)
    return done.stdout.strip()


@pytest.mark.parametrize("imports", ["import hairstudio", "import numpy, hairstudio"])
def test_numpy_advises_no_huge_pages_whichever_is_imported_first(imports):
    assert _advice(imports) == "False"


def test_the_users_choice_stands():
    assert _advice("import hairstudio", NUMPY_MADVISE_HUGEPAGE="1") == "True"
