#!/usr/bin/env bash
# Every repository path cited in README.md, docs/ and tests/ exists (run by .ci/run before
# cargo test). A citation is a token starting with one of the repository's top-level folders
# (src/ docs/ experiments/ reports/ examples/ benches/ tests/ assets/ .ci/); not citations:
# tokens inside a longer path (/tmp/x/src/a.rs, target/...), what follows `--out ` (a command's
# output), placeholders (DIR, NAME, <..>, {..}, $VAR, *, ...), and the lines of
# tests/cited_paths.ignore (paths cited as missing on purpose, e.g. by a test of the error).
set -euo pipefail
cd "$(dirname "$0")/.."
ignore=tests/cited_paths.ignore
[ -f "$ignore" ] || { echo "cited_paths: $ignore missing" >&2; exit 1; }
missing=0
checked=0
files=$(ls README.md docs/*.md tests/*.rs tests/*.sh 2>/dev/null)
for f in $files; do
  # -o: every match; the look-behind keeps tokens that start a path (not inside /tmp/..., a/b)
  while IFS=: read -r line tok; do
    [ -n "$tok" ] || continue
    # trailing punctuation of prose
    tok=${tok%%[.,;:)\]\'\`\"]}
    tok=${tok%%[.,;:)\]\'\`\"]}
    case $tok in
      *DIR*|*NAME*|*'<'*|*'{'*|*'$'*|*'*'*|*...*|*XXXX*|*'%'*) continue ;;
    esac
    if [ -f "$ignore" ] && grep -qxF -- "$tok" "$ignore"; then
      continue
    fi
    checked=$((checked + 1))
    if [ ! -e "$tok" ]; then
      echo "$f:$line: cites $tok, which does not exist" >&2
      missing=$((missing + 1))
    fi
  done < <(grep -noP '(?<![A-Za-z0-9_./~-])(?<!--out )(?:src|docs|experiments|reports|examples|benches|tests|assets|\.ci)/[A-Za-z0-9_./*<>{}$%-]*[A-Za-z0-9_/>}*]' "$f" || true)
done
if [ "$missing" -gt 0 ]; then
  echo "cited_paths: $missing cited path(s) missing (of $checked checked)" >&2
  exit 1
fi
echo "cited_paths: all $checked cited paths exist"
