" Vim syntax file
" Language:    STL specs of stlc (*.stl)
" Maintainer:  the stlc authors
"
" The groups follow the Pygments lexer's token classes (stlc/highlight.py), as the VS Code
" grammar does: declarations, temporal operators, Boolean words and symbols, constants,
" functions, units, numbers, comments, and the name each declaration declares. The block
" between the `operators:` markers is generated from the operator table (stlc/operators.py):
" after editing the table, run `python -m stlc.keyword_blocks --write`.

if exists("b:current_syntax")
  finish
endif

let s:cpo_save = &cpo
set cpo&vim

syn case match
" a keyword ends where a name would: `Gx` is a name, `G x` is always x
syn iskeyword @,48-57,_

syn keyword stlTodo TODO FIXME XXX NOTE contained
syn match stlComment /#.*$/ contains=stlTodo,@Spell

syn match stlDelimiter /[][(),]/
syn match stlTypeSep /:/ contained nextgroup=stlType skipwhite
syn match stlType /\h\w*/ contained

" a number not inside a name (`x1`), and the `s` of a bound in seconds (`2.5s`)
syn match stlNumber /\w\@1<!\%(\d\+\%(\.\d*\)\=\|\.\d\+\)\%([eE][+-]\=\d\+\)\=/ nextgroup=stlSeconds
syn match stlSeconds /s\>/ contained

" comparisons, arithmetic and a declaration's `=`; the Boolean symbols (below) come later, so
" that `->` and `<->` win over `-` and `<` where both start
syn match stlOperator /[<>]=\=\|[-+*\/=]/

" operators: begin generated keywords
syn keyword stlTemporal until release since always eventually historically once next U R S G F H O X
syn keyword stlBoolean implies iff or and not
syn match stlBooleanSymbol /<->\|->\|[|&!]/
syn keyword stlConstant true false inf
syn keyword stlFunction abs min max
syn keyword stlUnit deg rad
syn keyword stlDeclaration in
syn keyword stlDeclaration schema nextgroup=stlSchemaName skipwhite skipnl
syn match stlSchemaName /\%(\<\%(schema\|signal\|const\|let\|spec\|param\|in\|true\|false\|inf\|implies\|iff\|or\|and\|not\|until\|release\|since\|always\|eventually\|historically\|once\|next\|U\|R\|S\|G\|F\|H\|O\|X\|abs\|min\|max\|deg\|rad\)\>\)\@!\h\w*/ contained
syn keyword stlDeclaration signal nextgroup=stlSignalName skipwhite skipnl
syn match stlSignalName /\%(\<\%(schema\|signal\|const\|let\|spec\|param\|in\|true\|false\|inf\|implies\|iff\|or\|and\|not\|until\|release\|since\|always\|eventually\|historically\|once\|next\|U\|R\|S\|G\|F\|H\|O\|X\|abs\|min\|max\|deg\|rad\)\>\)\@!\h\w*/ contained nextgroup=stlTypeSep skipwhite
syn keyword stlDeclaration const nextgroup=stlConstName skipwhite skipnl
syn match stlConstName /\%(\<\%(schema\|signal\|const\|let\|spec\|param\|in\|true\|false\|inf\|implies\|iff\|or\|and\|not\|until\|release\|since\|always\|eventually\|historically\|once\|next\|U\|R\|S\|G\|F\|H\|O\|X\|abs\|min\|max\|deg\|rad\)\>\)\@!\h\w*/ contained
syn keyword stlDeclaration let nextgroup=stlLetName skipwhite skipnl
syn match stlLetName /\%(\<\%(schema\|signal\|const\|let\|spec\|param\|in\|true\|false\|inf\|implies\|iff\|or\|and\|not\|until\|release\|since\|always\|eventually\|historically\|once\|next\|U\|R\|S\|G\|F\|H\|O\|X\|abs\|min\|max\|deg\|rad\)\>\)\@!\h\w*/ contained
syn keyword stlDeclaration spec nextgroup=stlSpecName skipwhite skipnl
syn match stlSpecName /\%(\<\%(schema\|signal\|const\|let\|spec\|param\|in\|true\|false\|inf\|implies\|iff\|or\|and\|not\|until\|release\|since\|always\|eventually\|historically\|once\|next\|U\|R\|S\|G\|F\|H\|O\|X\|abs\|min\|max\|deg\|rad\)\>\)\@!\h\w*/ contained
syn keyword stlDeclaration param nextgroup=stlParamName skipwhite skipnl
syn match stlParamName /\%(\<\%(schema\|signal\|const\|let\|spec\|param\|in\|true\|false\|inf\|implies\|iff\|or\|and\|not\|until\|release\|since\|always\|eventually\|historically\|once\|next\|U\|R\|S\|G\|F\|H\|O\|X\|abs\|min\|max\|deg\|rad\)\>\)\@!\h\w*/ contained
" operators: end generated keywords

hi def link stlComment       Comment
hi def link stlTodo          Todo
hi def link stlDeclaration   Keyword
hi def link stlTemporal      Statement
hi def link stlBoolean       Operator
hi def link stlBooleanSymbol Operator
hi def link stlOperator      Operator
hi def link stlConstant      Constant
hi def link stlFunction      Function
hi def link stlUnit          Type
hi def link stlSeconds       Type
hi def link stlType          Type
hi def link stlNumber        Number
hi def link stlDelimiter     Delimiter
hi def link stlTypeSep       Delimiter
hi def link stlSchemaName    Structure
hi def link stlSignalName    Identifier
hi def link stlConstName     Constant
hi def link stlLetName       Identifier
hi def link stlSpecName      Function
hi def link stlParamName     Identifier

let b:current_syntax = "stl"

let &cpo = s:cpo_save
unlet s:cpo_save
