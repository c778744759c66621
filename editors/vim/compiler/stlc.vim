" Vim compiler file
" Compiler:    stlc check (the checker of stlc's STL specs)
" Maintainer:  the stlc authors
"
" `:make` checks the current file; each error's `error[CODE]: message` line and the
" ` --> FILE:LINE:COL` line under it become one quickfix entry.

if exists("current_compiler")
  finish
endif
let current_compiler = "stlc"

if exists(":CompilerSet") != 2
  command -nargs=* CompilerSet setlocal <args>
endif

let s:cpo_save = &cpo
set cpo&vim

CompilerSet makeprg=stlc\ check\ --color\ never\ %:S
CompilerSet errorformat=%Eerror[%*[^]]]:\ %m,%Wwarning[%*[^]]]:\ %m,%Z%*[\ ]-->\ %f:%l:%c,%-G%.%#

let &cpo = s:cpo_save
unlet s:cpo_save
