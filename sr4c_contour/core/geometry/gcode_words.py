"""
The words of a G-code program (ISO 6983 / RS-274): each line split into letter-number words.

What a line may hold: words (a letter and a number, ``G01``, ``X-12.5``, ``F 3000``: spaces
between letter and number allowed, no exponents), comments in parentheses ``( ... )`` (not
nested) and after ``;`` to the end of the line, a line number ``N`` as the first word (dropped),
a program number ``O`` as the first word (dropped). A line that starts with ``%`` marks the
start or end of the program and holds nothing else (a comment aside). Refused, with the line and
column: a block-delete ``/``, a character that starts no word, a letter without a number, an
unclosed comment, ``N`` or ``O`` that is not the line's first word.

A hand-written scanner: no parser library in the dependencies reads G-code, and the refusals
must name the column.
"""

from dataclasses import dataclass
import re

from sr4c_contour.core.errors import GeometryError

_NUMBER = re.compile(r'[ \t]*([+-]?(?:\d+\.?\d*|\.\d+))')


class GcodeError(GeometryError):
    """A G-code program is refused: the message starts with ``source:line:column:``."""

    def __init__(self, message: str, source: str, line: int, column: int) -> None:
        """
        Build the error with its location.

        :param message: what is wrong and what is expected.
        :param source: the file name, or ``<gcode>``.
        :param line: 1-based line number.
        :param column: 1-based column of the offending character or word.
        """
        super().__init__(f'{source}:{line}:{column}: {message}')
        self.source = source
        self.line = line
        self.column = column


@dataclass(frozen=True)
class Word:
    """
    One word of a line.

    :param letter: the upper-case letter.
    :param value: its number.
    :param text: the word as written (for messages), e.g. ``'g01'``.
    :param line: 1-based line number.
    :param column: 1-based column of the letter.
    """

    letter: str
    value: float
    text: str
    line: int
    column: int

    @property
    def code(self) -> int:
        """Return a G or M number in tenths (G1 -> 10, G90.1 -> 901), for exact comparison."""
        return round(self.value * 10.0)


@dataclass(frozen=True)
class Block:
    """
    The words of one line that holds any (line numbers and program numbers dropped).

    :param line: 1-based line number.
    :param words: the words in order.
    """

    line: int
    words: 'tuple[Word, ...]'


def split_words(text: str, source: str = '<gcode>') -> 'list[Block]':
    """
    Split a program into its lines' words.

    :param text: the program.
    :param source: name of the program for messages.
    :return: one block per line that holds words, in order.
    :raises GcodeError: naming the line and column of what cannot be read.
    """
    blocks = []
    for number, raw in enumerate(text.splitlines(), start=1):
        words = _line_words(raw, source, number)
        if words:
            blocks.append(Block(number, tuple(words)))
    return blocks


def _line_words(raw: str, source: str, line: int) -> 'list[Word]':
    """
    Scan one line.

    :param raw: the line without its end.
    :param source: name of the program.
    :param line: its 1-based number.
    :return: its words, line and program numbers dropped.
    :raises GcodeError: see :func:`split_words`.
    """
    words: 'list[Word]' = []
    position, first = 0, True
    stripped = raw.lstrip()
    if stripped.startswith('%'):
        rest = _without_comments(stripped[1:], source, line, len(raw) - len(stripped) + 2)
        if rest.strip():
            raise GcodeError(f"a '%' line marks the program's start or end and holds nothing "
                             f'else, got {raw.strip()!r}', source, line,
                             len(raw) - len(stripped) + 1)
        return words
    while position < len(raw):
        char = raw[position]
        column = position + 1
        if char in ' \t\r':
            position += 1
        elif char == ';':
            break
        elif char == '(':
            close = raw.find(')', position + 1)
            if close < 0:
                raise GcodeError("comment '(' is not closed on its line", source, line, column)
            position = close + 1
        elif char == '/':
            raise GcodeError("block delete '/' is not supported: remove the line or the '/'",
                             source, line, column)
        elif char.isalpha():
            match = _NUMBER.match(raw, position + 1)
            if match is None:
                raise GcodeError(f'{char!r} must be followed by a number', source, line, column)
            letter = char.upper()
            word = Word(letter, float(match.group(1)), raw[position:match.end()].strip(), line,
                        column)
            position = match.end()
            if letter in 'NO':
                if not first:
                    raise GcodeError(f'{word.text!r}: {letter} (a line or program number) must '
                                     f'be the first word of its line', source, line, column)
            else:
                words.append(word)
            first = False
        else:
            raise GcodeError(f'unexpected character {char!r}: a word is a letter and a number',
                             source, line, column)
    return words


def _without_comments(text: str, source: str, line: int, column: int) -> str:
    """
    Return a line's text with its comments removed.

    :param text: the text.
    :param source: name of the program.
    :param line: its 1-based line number.
    :param column: column of the text's first character.
    :return: the text outside comments.
    :raises GcodeError: for an unclosed comment.
    """
    kept, position = [], 0
    while position < len(text):
        char = text[position]
        if char == ';':
            break
        if char == '(':
            close = text.find(')', position + 1)
            if close < 0:
                raise GcodeError("comment '(' is not closed on its line", source, line,
                                 column + position)
            position = close + 1
            continue
        kept.append(char)
        position += 1
    return ''.join(kept)
