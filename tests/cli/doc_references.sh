#!/usr/bin/env bash
# Every document a comment, test or page cites must be in the repository:
# - no citation of the design notes that live beside the repository, not in it: the word "spec"
#   followed by a section sign, a path into the parent folder's "shared" tree, or that tree's "spec"
#   folder (the patterns are spelled with character classes so that this file does not match itself);
# - outside docs/, algorithm.md and environments.md only as docs/algorithm.md and docs/environments.md;
# - every "algorithm.md §X.Y" / "environments.md §X" (with or without docs/, link form included) names
#   a section heading ("## X. ..." or "### X.Y ...") that exists in that page.
# Scans include/ tests/ examples/ bench/ tools/ docs/ cmake/ .ci/, README.md and CMakeLists.txt, text
# files only, this script excepted. Prints file:line: reason for each offence; exits 1 if any.
# Usage: doc_references.sh SOURCE_DIR
set -euo pipefail
src="${1:?usage: doc_references.sh SOURCE_DIR}"
cd "$src"
self="tests/cli/doc_references.sh"
for page in docs/algorithm.md docs/environments.md; do
  [[ -f "$page" ]] || { echo "$page: missing"; exit 1; }
done
paths=()
for p in include tests examples bench tools docs cmake .ci README.md CMakeLists.txt; do
  [[ -e "$p" ]] && paths+=("$p")
done
find "${paths[@]}" -type f ! -path "$self" -print0 | perl -0ne '
  BEGIN {
    local $/ = "\n";
    for my $page ("algorithm", "environments") {
      open(my $fh, "<", "docs/$page.md") or die "docs/$page.md: $!";
      while (<$fh>) { $sections{$page}{$1} = 1 if /^#{2,3}\s+(\d+(?:\.\d+)?)\.?\s/; }
      close $fh;
    }
    $bad = 0;
  }
  chomp;
  my $file = $_;
  next if -B $file;
  open(my $fh, "<", $file) or next;
  local $/ = "\n";
  my $in_docs = $file =~ m{^docs/};
  while (my $line = <$fh>) {
    my @why;
    push @why, "a section of the outside spec" if $line =~ /sp[e]c \xC2\xA7/;
    push @why, "a path into the outside shared folder" if $line =~ m{\.\./sh[a]red};
    push @why, "a path into the outside spec folder" if $line =~ m{sh[a]red/sp[e]c};
    push @why, "\"$1.md\" without docs/" if !$in_docs && $line =~ m{(?<!docs/)\b(algorithm|environments)\.md};
    while ($line =~ m{\b(algorithm|environments)\.md\)?\s*§(\d+(?:\.\d+)?)}g) {
      push @why, "$1.md §$2: no such section" unless $sections{$1}{$2};
    }
    if (@why) { $bad = 1; printf "%s:%d: %s\n", $file, $., join("; ", @why); }
  }
  close $fh;
  END { exit $bad; }
'
