" Driven by tests/test_editor_clients.py: Vim (8.0+, in Ex mode) with editors/vim on the
" runtimepath. For each file listed in $STLC_FILES it records the filetype and each line's
" syntax group at every byte; then it indents $STLC_INDENT with `gg=G`, runs `:make` on
" $STLC_BROKEN, and writes all of it to $STLC_REPORT (JSON), as nvim_syntax.lua does.
set hidden
filetype plugin indent on
syntax on
let s:report = {'files': {}}
for s:path in readfile($STLC_FILES)
  execute 'edit ' . fnameescape(s:path)
  let s:lines = []
  for s:lnum in range(1, line('$'))
    call add(s:lines, map(range(1, len(getline(s:lnum))),
          \ {_, col -> synIDattr(synID(s:lnum, col, 1), 'name')}))
  endfor
  let s:report.files[s:path] = {'filetype': &filetype, 'lines': s:lines}
  bwipeout!
endfor
execute 'edit ' . fnameescape($STLC_INDENT)
let s:report.commentstring = &commentstring
normal! gg=G
let s:report.indented = getline(1, '$')
execute 'edit ' . fnameescape($STLC_BROKEN)
silent make
let s:report.quickfix = map(getqflist(), {_, e -> {'lnum': e.lnum, 'col': e.col,
      \ 'text': e.text, 'type': e.type, 'valid': e.valid, 'file': bufname(e.bufnr)}})
call writefile([json_encode(s:report)], $STLC_REPORT)
qall!
