" Vim indent file
" Language:    STL specs of stlc (*.stl)
" Maintainer:  the stlc authors
"
" A declaration starts at column 0 (every declaration starts with its keyword, and newlines
" mean nothing to the grammar). A line that continues one is indented a 'shiftwidth' for each
" bracket still open since the declaration's first line (at least one); a line that starts
" with a closing bracket lines up with the line that opened it. `stlc fmt` writes each
" declaration on one line, so this only matters while typing a long one.

if exists("b:did_indent")
  finish
endif
let b:did_indent = 1

setlocal indentexpr=GetStlIndent(v:lnum)
setlocal indentkeys=0),0],0#,!^F,o,O
setlocal nolisp
setlocal autoindent

let b:undo_indent = "setlocal indentexpr< indentkeys< lisp< autoindent<"

if exists("*GetStlIndent")
  finish
endif

let s:cpo_save = &cpo
set cpo&vim

" operators: begin generated declaration
let s:declaration = '^\s*\<\%(schema\|signal\|const\|let\|spec\|param\)\>'
" operators: end generated declaration

" The code of a line, without its comment (the grammar has no strings, so `#` always starts one).
function! s:Code(lnum) abort
  return substitute(getline(a:lnum), '#.*$', '', '')
endfunction

" How many brackets a line opens, less those it closes.
function! s:Opened(code) abort
  return len(substitute(a:code, '[^([]', '', 'g')) - len(substitute(a:code, '[^)\]]', '', 'g'))
endfunction

function! GetStlIndent(lnum) abort
  let code = s:Code(a:lnum)
  if code =~# s:declaration
    return 0
  endif
  let prev = prevnonblank(a:lnum - 1)
  while prev > 0 && s:Code(prev) =~# '^\s*$'
    let prev = prevnonblank(prev - 1)
  endwhile
  if prev == 0
    return 0
  endif
  " the declaration this line continues, and the brackets open from it up to this line
  let start = prev
  while start > 1 && s:Code(start) !~# s:declaration
    let start -= 1
  endwhile
  if s:Code(start) !~# s:declaration
    return indent(prev)
  endif
  let open = 0
  for l in range(start, prev)
    let open += s:Opened(s:Code(l))
  endfor
  if code =~# '^\s*[)\]]'
    return indent(start) + shiftwidth() * max([open - 1, 0])
  endif
  return indent(start) + shiftwidth() * max([open, 1])
endfunction

let &cpo = s:cpo_save
unlet s:cpo_save
