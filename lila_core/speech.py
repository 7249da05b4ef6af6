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

_WORDS = r"please|pls|just|now|ok|okay|and|but|so|hey|hi|hello|robot|arm|oh|right|alright"
#: words before what a clause says ("hey robot, ..."), each followed by spaces or punctuation
_FILLER = rf"(?:(?:{_WORDS})[\s,!.]+)*"
#: the same, with the interjections a person shouts before "stop" ("no, stop!", "wait, stop")
_STOP_FILLER = rf"(?:(?:{_WORDS}|no|wait|hold on)[\s,!.]+)*"
#: a clause that asks the arm to stop or stay still
_STOP = re.compile(rf"^{_STOP_FILLER}(?:(?:stop|halt|freeze|abort|emergency stop)\b|"
                   r"(?:stay still|hold still|(?:do not|don't|dont) move)(?: (?:please|now|anymore))?$)")
#: "stop" inside a clause ("can you stop?", "I said stop", "you need to stop"), unless it is negated
_STOP_WORD = re.compile(r"\b(?:stop|halt|freeze)\b")
_NOT_STOP = re.compile(r"\b(?:don't|dont|do not|never|not|no need to|won't|will not)\s+(?:\w+\s+)?"
                       r"(?:stop|halt|freeze)\b")
#: a clause that opens with a negation: "don't ...", "never ...", "no ...", "i don't want ...", "you shouldn't ..."
_NEG_CLAUSE = re.compile(
    rf"^{_FILLER}(?:(?:i|you|we|it|robot)\s+)?(?:really\s+)?(?:don't|dont|do not|doesn't|does not|didn't|did not|"
    r"never|no|not|won't|will not|wouldn't|would not|shouldn't|should not|mustn't|must not|can't|cannot|can not|"
    r"avoid|quit|cease|refrain|forget|cancel|never ?mind)\b")
#: a negation anywhere: "... should not go ...", "leave the banana alone / where it is", "keep it out of ..."
_NEG_ANYWHERE = re.compile(
    r"\b(?:should not|shouldn't|must not|mustn't|(?:don't|do not|dont) want|rather (?:you )?(?:didn't|not)|"
    r"never ?mind|leave\b.*\b(?:alone|where it is|where they are|be)|stay away|keep (?:away|off)|"
    r"keep\b.*\b(?:out of|away from)|hands off)\b")
#: clauses that say how, not what not to do: "no rush", "not too fast", "you don't have to hurry"; and the
#: interjections of a correction ("no wait, put the banana ...")
_MANNER = re.compile(r"^(?:(?:no|not) (?:rush|hurry|too fast|so fast|too quickly)|(?:you )?(?:don't|do not|dont) "
                     r"(?:have to |need to )?(?:hurry|rush)|no|nope|no wait|wait|oh no|sorry|no sorry)$")
#: a question word or an auxiliary verb first: "how many ...", "is the coffee hot", "do you ..."
_QUESTION = re.compile(
    rf"^{_FILLER}(?:what|what's|whats|why|when|where|where's|who|who's|whose|whom|which|how|how's|"
    r"is|isn't|are|aren't|was|wasn't|were|weren't|am|does|doesn't|did|didn't|has|hasn't|have|haven't|"
    r"should|may|might|do (?:you|i|we|they|it|these|those|the)\b)\b")
#: asking to be told, not for the arm to act: "tell me if ...", "can you see ...", "I wonder whether ..."
_ASKS_TO_KNOW = re.compile(r"\b(?:tell me|let me know|find out|wonder|(?:check|see|know) (?:if|whether|what|how)|"
                           r"(?:can|could) you see)\b")
#: a polite request phrased as a question: "can you ...", "would you mind ...", "how about ...", "..., will you?"
_POLITE = re.compile(
    rf"^{_FILLER}(?:(?:can|could|would|will|may) (?:you|u|i|we)\b|(?:would|do) you mind\b|is it possible\b|"
    r"why (?:don't|dont) (?:you|we)\b|how about\b|shall (?:we|i)\b|let's\b)"
    r"|,\s*(?:will|would|can|could) you\??$|,\s*(?:ok|okay|please)\??$")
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
    clauses = [c.strip() for c in _CLAUSES.split(t) if c.strip()]
    if any(_STOP.match(c) or (_STOP_WORD.search(c) and not _NOT_STOP.search(c)) for c in [t, *clauses]):
        return Screened("stop", REASONS["stop"])  # STOP wins: "no, stop!", "robot, don't move", "can you stop?"
    negating = [c for c in clauses if _NEG_CLAUSE.match(c) and not _MANNER.match(c)]
    if negating or _NEG_ANYWHERE.search(t):
        return Screened("negated", REASONS["negated"])
    polite = bool(_POLITE.search(t))
    if _ASKS_TO_KNOW.search(t) or (not polite and (t.endswith("?") or _QUESTION.match(t))):
        return Screened("question", REASONS["question"])
    return Screened("request")
