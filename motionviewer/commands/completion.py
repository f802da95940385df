"""``motionviewer completion bash|zsh``: print a shell completion script.

Made from the parser itself, so it knows every command, option and choice; no dependency (a
completion library such as argcomplete would re-run Python, with its start-up, on every Tab).
Install with ``motionviewer completion bash > ~/.local/share/bash-completion/completions/motionviewer``
or ``eval "$(motionviewer completion bash)"`` in ``~/.bashrc`` (zsh: ``completion zsh`` in
``~/.zshrc``).
"""

from __future__ import annotations

import argparse
import shlex

__all__ = ["completion_script"]


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("completion", help="print a shell completion script (bash or zsh)",
                       description="Print a completion script: eval \"$(motionviewer completion bash)\" in ~/.bashrc, "
                                   "or save it as ~/.local/share/bash-completion/completions/motionviewer.")
    p.add_argument("shell", nargs="?", default="bash", choices=["bash", "zsh"], help="the shell (default bash)")
    p.set_defaults(func=run)


def _words(items) -> str:
    return shlex.quote(" ".join(sorted(set(items))))


def completion_script(shell: str = "bash") -> str:
    """The completion script for ``shell`` (``"bash"`` or ``"zsh"``, which runs it through
    ``bashcompinit``)."""
    from motionviewer.cli import build_parser, option_strings

    parser = build_parser()
    # argparse has no public API for the sub-commands; its one sub-parsers action holds them
    commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices  # noqa: SLF001
    cases, choice_cases = [], []
    for name, sp in commands.items():
        cases.append(f"        {name}) opts={_words(option_strings(sp) + ['--help'])} ;;")
        for a in sp._actions:  # noqa: SLF001
            if a.option_strings and a.choices:
                pattern = "|".join(f"{name}:{o}" for o in a.option_strings)
                choice_cases.append(f"        {pattern}) COMPREPLY=($(compgen -W {_words(map(str, a.choices))} -- \"$cur\")); return ;;")
    top = _words(list(commands) + option_strings(parser))
    body = f"""_motionviewer() {{
    local cur="${{COMP_WORDS[COMP_CWORD]}}" prev="${{COMP_WORDS[COMP_CWORD-1]}}" cmd="" opts="" i
    for ((i = 1; i < COMP_CWORD; i++)); do
        case "${{COMP_WORDS[i]}}" in -*) ;; *) cmd="${{COMP_WORDS[i]}}"; break ;; esac
    done
    if [[ -z "$cmd" ]]; then
        COMPREPLY=($(compgen -W {top} -- "$cur")); return
    fi
    case "$cmd:$prev" in
{chr(10).join(choice_cases)}
    esac
    case "$cmd" in
{chr(10).join(cases)}
    esac
    if [[ "$cur" == -* ]]; then
        COMPREPLY=($(compgen -W "$opts" -- "$cur"))
    else
        COMPREPLY=($(compgen -f -- "$cur"))
    fi
}}
complete -o filenames -o bashdefault -F _motionviewer motionviewer
"""
    if shell == "zsh":
        body = "autoload -U +X bashcompinit && bashcompinit\n" + body
    return "# motionviewer shell completion (motionviewer completion " + shell + ")\n" + body


def run(args: argparse.Namespace) -> int:
    print(completion_script(args.shell), end="")
    return 0
