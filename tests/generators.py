"""Running a stage's or a pipeline's generator to its end in tests."""


def run_to_end(generator) -> tuple[list, object]:
    """(everything the generator yielded, the value it returned)."""
    yielded = []
    while True:
        try:
            yielded.append(next(generator))
        except StopIteration as finished:
            return yielded, finished.value
