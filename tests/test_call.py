"""ros_glue.services.call with a stand-in client: a request unanswered for its patience is sent
again, and whichever copy is answered first is the answer."""
import threading
from concurrent.futures import Future

import pytest

from ros_glue.services import call


class SlowService:
    """A client whose copies of a request are answered only when the test says so."""
    srv_name = "/slow/service"

    def __init__(self):
        self.copies: list[Future] = []
        self.second_sent = threading.Event()

    def wait_for_service(self, timeout_sec=None):
        return True

    def call_async(self, request):
        self.copies.append(Future())
        if len(self.copies) == 2:
            self.second_sent.set()
        return self.copies[-1]


def test_a_slow_first_copy_answered_after_the_second_was_sent_is_the_answer():
    service, sent = SlowService(), []

    def answer_the_first_copy_late():
        assert service.second_sent.wait(timeout=10)
        service.copies[0].set_result("first copy's answer")

    answering = threading.Thread(target=answer_the_first_copy_late)
    answering.start()
    try:
        response = call(service, "request", timeout=30, patience=0.05,
                        on_sent=lambda: sent.append(len(service.copies)))
    finally:
        answering.join()
    assert response == "first copy's answer"
    assert len(service.copies) >= 2  # it was sent again, yet the first answer was taken
    assert sent == [1]  # on_sent: once, when the first copy went out


def test_a_service_that_never_answers_times_out():
    with pytest.raises(TimeoutError, match="/slow/service did not answer"):
        call(SlowService(), "request", timeout=0.3, patience=0.05)
