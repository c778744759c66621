" Vim filetype plugin
" Language:    STL specs of stlc (*.stl)
" Maintainer:  the stlc authors

if exists("b:did_ftplugin")
  finish
endif
let b:did_ftplugin = 1

let s:cpo_save = &cpo
set cpo&vim

" `#` comments to the end of the line (the grammar's only comment): `gcc` (Neovim 0.10+, or
" vim-commentary) toggles them, `gq` and automatic wrapping continue them
setlocal commentstring=#\ %s
setlocal comments=:#
setlocal formatoptions-=t formatoptions+=croql
" names are [A-Za-z_][A-Za-z0-9_]*: `w`, `*` and completion take them whole
setlocal iskeyword=@,48-57,_
" `stlc fmt` indents nothing; continuation lines of a long declaration take 4 spaces
setlocal expandtab shiftwidth=4 softtabstop=4
" `gf` on a schema name opens NAME.schema.toml beside the spec
setlocal suffixesadd=.schema.toml
" `:make` runs `stlc check` on this file and lists its errors (see compiler/stlc.vim)
compiler stlc

let b:undo_ftplugin = "setlocal commentstring< comments< formatoptions< iskeyword<"
      \ . " expandtab< shiftwidth< softtabstop< suffixesadd< makeprg< errorformat<"

let &cpo = s:cpo_save
unlet s:cpo_save
