"""Import circles between the modules of each crate: a module's references (`use crate::...`,
`use super::...`, `crate::a::b` paths, a child's `child::` paths; a name re-exported at a
root resolved to the module that defines it) form a graph; a circle in it is an error.
Usage: module-cycles.py SRC_DIR...; exits 1 when any crate has one. Heuristic (it reads the
text, not the compiler's resolution), so it errs towards finding a circle, never hides one
it can read."""
import os,re,sys
def mods(src):
    out={}
    for root,_,files in os.walk(src):
        for f in files:
            if not f.endswith('.rs'): continue
            p=os.path.join(root,f)
            rel=os.path.relpath(p,src)[:-3]
            parts=rel.split('/')
            if parts[0]=='bin': continue
            if parts[-1] in('mod','lib','main'): parts=parts[:-1]
            out['::'.join(parts)]=p
    return out
def clean(t):
    i=t.find('#[cfg(test)]\nmod tests')
    if i<0: i=t.find('#[cfg(test)]\nmod ')
    if i>=0: t=t[:i]
    return '\n'.join(l for l in t.split('\n') if not l.strip().startswith('//'))
def expand(s):
    # expand a{b, c::{d, e}} into paths
    s=s.strip()
    m=re.match(r'^([\w:]*?)\{(.*)\}$',s,re.S)
    if not m: return [s]
    pre,inner=m.group(1),m.group(2)
    parts=[];depth=0;cur=''
    for ch in inner:
        if ch=='{': depth+=1
        if ch=='}': depth-=1
        if ch==',' and depth==0: parts.append(cur);cur=''
        else: cur+=ch
    parts.append(cur)
    out=[]
    for p in parts:
        p=p.strip()
        if not p: continue
        for e in expand(p): out.append(pre+e)
    return out
bad=False
for src in sys.argv[1:]:
    m=mods(src); names=set(m)
    texts={k:clean(open(p).read()) for k,p in m.items()}
    defs={}
    for k,t in texts.items():
        for n in re.findall(r'^\s*pub(?:\([\w:]+\))? (?:struct|enum|fn|trait|const|type|static|use [\w:]*?::)\s*(\w+)',t,re.M):
            pass
        for n in re.findall(r'^pub(?:\([\w:]+\))? (?:struct|enum|fn|trait|const|type|static) (\w+)',t,re.M):
            defs.setdefault(n,k)
        for n in re.findall(r'^    pub(?:\([\w:]+\))? (?:const|fn) (\w+)',t,re.M):
            pass
    g={k:set() for k in m}
    for name,t in texts.items():
        parent=name.rsplit('::',1)[0] if '::' in name else ''
        paths=[]
        for u in re.findall(r'\buse\s+((?:crate|super|self)::[^;]*);',t,re.S):
            paths+=expand(re.sub(r'\s+',' ',u).replace(' ',''))
        for x in re.findall(r'(?<![\w:])((?:crate|super)::(?:\w+::)*\w+)',t): paths.append(x)
        for c in names:
            if c.startswith(name+'::' if name else '') and c.count('::')==(name.count('::')+1 if name else 0):
                short=c.rsplit('::',1)[-1]
                if re.search(rf'(?<![\w:]){short}::',t): paths.append('self::'+short)
        for pth in paths:
            segs=pth.split('::')
            if segs[0]=='crate': base=[]
            elif segs[0]=='super': base=parent.split('::') if parent else []
            elif segs[0]=='self': base=name.split('::') if name else []
            else: continue
            segs=[s for s in base+segs[1:] if s and s not in('*','self')]
            best=None
            for k in range(len(segs),0,-1):
                c='::'.join(segs[:k])
                if c in names: best=c; break
            # item name right after best module (or at root) defined elsewhere (re-export)
            k=len(best.split('::')) if best else 0
            if k<len(segs):
                item=segs[k]
                if item in defs and (best is None or defs[item]!=best):
                    # re-exported: depends on the defining module
                    if best is None or best=='' : best=defs[item]
                    elif item not in texts.get(best,''): best=defs[item]
            if best and best!=name: g[name].add(best)
    def reach(a,b,seen):
        if a==b: return True
        for n in g.get(a,()):
            if n not in seen:
                seen.add(n)
                if reach(n,b,seen): return True
        return False
    cyc=sorted({tuple(sorted((a,b))) for a in g for b in g[a] if reach(b,a,set())})
    print(src,'circles:',cyc if cyc else 'none')
    if cyc: bad=True
sys.exit(1 if bad else 0)
