"""What kind of thing a typed instruction is: a request, a question, a request not to do something, or STOP.

A sentence embedding places "don't touch the banana" next to "put the banana in the basket" and "is the coffee
hot" next to "pour the coffee": it does not see negation or questions. So every instruction is screened here
before it is grounded, whatever grounding the session uses: questions and negated requests are refused with a
reason the person can act on, and a typed "stop" is STOP, as the key is. The rules are plain English word
patterns, deliberately conservative towards refusing: a refused request costs a rephrasing, a negation taken as
a request moves the arm toward what the person asked it to leave alone.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Literal

Kind = Literal["request", "question", "negated", "stop"]

#: why a text that is not a request is refused, as the person is told
REASONS: dict[str, str] = {
    "question": "that sounded like a question, not a request: say what the arm should do "
                "(e.g. 'put the banana in the basket')",
    "negated": "that sounded like something the arm should not do: say what it should do instead",
    "stop": "STOP: the arm stops (press reset to go on)",
}

_FILLER = r"(?:(?:please|pls|just|now|ok|okay|and|but|so|hey|robot|arm|oh)\s+)*"
#: the whole text asks the arm to stop or stay still
_STOP = re.compile(rf"^{_FILLER}(?:(?:stop|halt|freeze|abort|emergency stop)\b|"
                   r"(?:stay still|hold still|(?:do not|don't|dont) move)(?: (?:please|now|anymore))?[.!]*$)")
#: a clause that opens with a negation: "don't ...", "never ...", "no ...", "i don't want ...", "you shouldn't ..."
_NEG_CLAUSE = re.compile(
    rf"^{_FILLER}(?:(?:i|you|we|it|robot)\s+)?(?:don't|dont|do not|doesn't|does not|didn't|did not|never|"
    r"no|not|won't|will not|wouldn't|would not|shouldn't|should not|mustn't|must not|can't|cannot|can not|"
    r"avoid|quit|cease|refrain)\b")
_LEAVE_ALONE = re.compile(r"\bleave\b.*\balone\b|\bkeep (?:away|off)\b|\bhands off\b")
#: a question word or an auxiliary verb first: "how many ...", "is the coffee hot", "do you ..."
_QUESTION = re.compile(
    r"^(?:what|what's|whats|why|when|where|where's|who|who's|whose|whom|which|how|how's|"
    r"is|isn't|are|aren't|was|wasn't|were|weren't|am|does|doesn't|did|didn't|has|hasn't|have|haven't|"
    r"should|shall|may|might|do (?:you|i|we|they|it|these|those|the)\b)\b")
#: a polite request phrased as a question: "can you ...", "could i have ...", "would you mind ..."
_POLITE = re.compile(rf"^{_FILLER}(?:can|could|would|will|may) (?:you|u|i|we) |^{_FILLER}would you mind\b")
_CLAUSES = re.compile(r"[,;:.!]+|\s+(?:and|then|but)\s+")


@dataclass(frozen=True)
class Screened:
    """A text's kind, and for anything but a request the reason it is not grounded."""

    kind: Kind
    reason: str | None = None


def _normal(text: str) -> str:
    text = text.lower().replace("\u2019", "'").replace("`", "'")
    return re.sub(r"\s+", " ", text).strip()


def screen(text: str) -> Screened:
    """Classify one typed instruction (see the module's docstring for why)."""
    t = _normal(text)
    if _STOP.match(t):
        return Screened("stop", REASONS["stop"])
    clauses = [c.strip() for c in _CLAUSES.split(t) if c.strip()]
    if _LEAVE_ALONE.search(t) or any(_NEG_CLAUSE.match(c) for c in clauses):
        return Screened("negated", REASONS["negated"])
    polite = bool(_POLITE.match(t))
    if not polite and (t.endswith("?") or _QUESTION.match(t)):
        return Screened("question", REASONS["question"])
    return Screened("request")
